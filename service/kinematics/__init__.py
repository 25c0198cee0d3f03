"""Kinematics over HTTP: inverse (``ik/``) and forward (``fk/``) side by side, sharing one call
dependency (``deps.py``) and one micro-batcher type (``batching.py``), and the IK stream over
a WebSocket (``stream.py``)."""
