"""The analysis over replicas: every replica's runs classified and reduced (:mod:`.aggregate`), and what each point cost (:mod:`.cost`)."""
