"""robot-gateway: the V0.4.0 robot interface over Zenoh.

``gateway.transport`` speaks the wire contract, ``gateway.server`` serves the catalog on
a backend, ``gateway.client`` is the Python SDK.
"""

import importlib as _importlib

__version__ = "0.1.0"


def _check_schemas() -> None:
    """Refuse, by name, a ``schemas`` that is not this project's.

    The project's top-level package has the generic name ``schemas``. Python looks in a
    script's folder (the working directory for ``python -c`` and the REPL) before
    anything installed, and with an editable install (``pip install -e .``) a plain
    folder named ``schemas`` there (what ``rgw schema --all --out schemas`` writes)
    became an empty namespace package that hid the real one: ``import gateway.client``
    then failed deep inside with "cannot import name ... (unknown location)".
    """
    mod = _importlib.import_module("schemas")
    if getattr(mod, "CONTRACT_VERSION", None) is None:
        where = ", ".join(getattr(mod, "__path__", None) or [str(getattr(mod, "__file__", "?"))])
        raise ImportError(
            f"`import schemas` found {where}, not robot-gateway's schemas package: a folder "
            "or module named `schemas` in the script's folder (or the working directory) "
            "hides it; rename that folder (e.g. `rgw schema --all --out json-schemas`) or "
            "run the script from another folder"
        )


_check_schemas()
