"""The trust boundary every receiver passes messages through (docs/security.md).

:mod:`catchwater_trust.wire` says what a message from the domain may hold (sizes, counts, finite
floats, known enums); :mod:`catchwater_trust.gate` checks a state message's signature, content and
freshness before a node acts on it. Both sit below the nodes so that the game, the sim, the viz and
the clients share one definition; they need the message layer and the part model, nothing above.
"""
