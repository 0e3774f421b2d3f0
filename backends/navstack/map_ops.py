"""The map services of :class:`~.stack.NavStack`: naming, building and saving a map
(``mapping_node``), loading and removing maps (``map_manager``). A mixin, so the stack's
state stays in one object; its attributes and helpers are the stack's (declared here for
the type checker only).
"""

from __future__ import annotations

import threading
from typing import TYPE_CHECKING, Any

from .map_store import GridMap, MapError, MapStore
from .worker import EngineError, EngineProcess


class NavError(Exception):
    """A well-formed request that cannot be done now; the message says why."""


class MapOps:
    if TYPE_CHECKING:
        _lock: threading.RLock
        store: MapStore
        saving: str | None
        map_name: str | None
        building: str | None
        mapping: bool
        localizing: bool
        loaded: str | None
        _built: GridMap | None
        _map_odom: Any
        _map_changed: threading.Event

        def require(self, node: str, endpoint: str = "") -> None: ...
        def _engine(self) -> EngineProcess: ...
        def _stop_estimators(self) -> None: ...
        def _set_loaded(self, name: str, grid: GridMap) -> None: ...
        def _save_state(self) -> None: ...
        def _start_localization(self, pose: Any = None, cov: Any = None) -> str: ...

    # --- mapping ----------------------------------------------------------------------

    def set_map_name(self, name: str) -> str:
        with self._lock:
            self.require("mapping_node")
            if self.store.exists(name) or (self.store.folder / f"{name}.yaml").exists():
                raise NavError(
                    f"a map named {name!r} exists already: remove it first, or pick another name"
                )
            if self.saving:
                raise NavError(f"the map {self.saving!r} is being saved")
            if name == self.building:
                raise NavError(f"{name!r} is the map being built: pick another name")
            # ruling 13: the name is for the next start_mapping; a run keeps its own
            self.map_name = name
            if self.mapping:
                return (
                    f"the next map is saved as {name!r}; the map being built is still saved "
                    f"as {self.building!r}"
                )
            return f"the next map is saved as {name!r}"

    def start_mapping(self) -> str:
        with self._lock:
            self.require("mapping_node")
            if self.mapping:
                raise NavError(
                    f"mapping runs already (map {self.building!r}); finish_mapping first"
                )
            if not self.map_name:
                raise NavError("no map name: call /mapping_node/set_map_name first")
            self._engine().call("start_mapping")
            self.localizing = False
            self.mapping = True
            self.building, self.map_name = self.map_name, None
            self._map_odom = None
            self._built = None
            return f"mapping started (map {self.building!r})"

    def finish_mapping(self) -> str:
        with self._lock:
            self.require("mapping_node")
            if not self.mapping or not self.building:
                raise NavError("mapping is not running: start_mapping first")
            name = self.building
            self.saving = name
        try:
            grid: GridMap = self._engine().call("finish_mapping", timeout=120.0)
            path = self.store.save(name, grid)
        except (EngineError, MapError, ValueError) as e:
            with self._lock:
                self.saving = None
            raise NavError(f"the map {name!r} was not saved: {e}; mapping goes on") from e
        with self._lock:
            self.saving = None
            self._stop_estimators()
            self.mapping = False
            self.building = None
            self._built = None
            self._map_changed.set()
        size = f"{grid.width} x {grid.height} cells at {grid.resolution} m"
        return f"saved the map {name!r} ({size}) to {path}"

    # --- maps -------------------------------------------------------------------------

    def load_map(self, name: str) -> str:
        """Load map ``name`` for localization: read and checked in the estimators'
        process (:func:`.worker.load_map`), so no file, however large or hostile, costs
        the control loop's interpreter anything."""
        self.store.path(name)  # the name's rule, here, before anything else
        with self._lock:
            try:
                grid = self._engine().call("load_map", str(self.store.folder), name)
            except EngineError as e:
                raise NavError(str(e)) from e
            self._set_loaded(name, grid)
            self._save_state()
            if self.localizing:
                return f"loaded {name!r}; " + self._start_localization()
            return f"loaded {name!r}"

    def remove_map(self, name: str) -> str:
        with self._lock:
            if name == self.loaded:
                raise NavError(
                    f"{name!r} is the map loaded for localization: load another map first"
                )
            if name == self.saving:
                raise NavError(f"{name!r} is being saved")
            try:
                self.store.remove(name)
            except MapError as e:
                raise NavError(str(e)) from e
            return f"removed {name!r}"
