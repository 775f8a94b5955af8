"""Judging: the state of a run against its hold and whether a point is decided (:mod:`.judge`, the one judge), and the verdict on the letter's claims (:mod:`.verdict`)."""
