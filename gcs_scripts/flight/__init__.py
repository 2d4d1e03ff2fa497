"""Flying cases: the flight card (:mod:`.plan`), a case flown and scored over MAVLink
(:mod:`.cases`), the two processes started for a flight or a session (:mod:`.session`), and the
same flight core stepped in one Python loop (:mod:`.inprocess`)."""
