"""After a flight: the flight record (:mod:`.flight_record`), telemetry turned into records
(:mod:`.recording`), scoring against paper Table 4 (:mod:`.scoring`) and the plots (:mod:`.plots`)."""
