"""What a study asks for.

:mod:`.spec`: the ``[study]`` table (its option groups in :mod:`.options`);
:mod:`.plan`: its runs, each a scene of its own.
"""
