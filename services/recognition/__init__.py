"""Recognition service: the paper's model-based ICP (phase 2), made robust and fast.

``core.recognize`` is the pure entry point; ``service.register`` wires it on ``binpick/recognition/recognize``.
"""
