"""Issue 15's probes, each a test that reproduced the fault before its fix."""
