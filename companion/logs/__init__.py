"""Flight logs: the MCAP layout (:mod:`.layout`), JSON Schemas from the dataclasses (:mod:`.schema`), Foxglove's
well-known types (:mod:`.foxglove`), reading and crash recovery (:mod:`.mcapio`), and the ``companion log`` tools
(info, export, replay, convert, plot). The recorder itself is :mod:`companion.recorder`.
"""
