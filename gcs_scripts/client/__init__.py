"""The ground-station client library: the vehicle connection (:mod:`.vehicle`), the parameter and
mission protocols (:mod:`.protocols`), the fast receive path (:mod:`.receive`), vehicle-time waits
(:mod:`.waits`), PX4 mode numbers (:mod:`.px4_modes`) and mission files (:mod:`.mission_files`)."""
