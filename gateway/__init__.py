"""robot-gateway: the V0.4.0 robot interface over Zenoh.

``gateway.transport`` speaks the wire contract, ``gateway.server`` serves the catalog on
a backend, ``gateway.client`` is the Python SDK.
"""

__version__ = "0.1.0"
