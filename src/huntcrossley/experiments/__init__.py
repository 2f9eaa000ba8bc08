"""The studies built on the library: the paper's scenarios (:mod:`.scenarios`), the section III
comparison (:mod:`.comparison`), the material battery (:mod:`.battery`), the section IV GuAPE
simulations (:mod:`.simulate`), and the section VI teleoperation's report (:mod:`.teleop_report`:
whether the paper's values apply, the text report), and the studies the reproduction report lays
out (:mod:`.reproduction`, each run once with every number its section quotes) and the calibration
of the intervals (:mod:`.calibration`). The sweeps over many conditions are :mod:`huntcrossley.sweep`."""
