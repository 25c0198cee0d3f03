"""Forward kinematics over HTTP: where the end effector settles for cable lengths
(``POST …/fk``)."""
