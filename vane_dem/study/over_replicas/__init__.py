"""The analysis over replicas.

:mod:`.aggregate`: every replica's runs classified and reduced;
:mod:`.cost`: what each point cost, from the records.
"""
