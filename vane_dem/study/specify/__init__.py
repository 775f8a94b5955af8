"""What a study asks for: the ``[study]`` table (:mod:`.spec`, its option groups in :mod:`.options`) and its runs (:mod:`.plan`)."""
