"""Recording and replay: a gateway's topics into MCAP files and back onto Zenoh.

``channels`` says what can be recorded and its JSON Schemas, ``mcapfile`` writes files
that survive a full disk and reads damaged ones, ``fileinfo`` summarises a recording,
``recorder`` and ``player`` do the work (``rgw record``, ``rgw play``). See docs/recording.md.
"""

from .channels import ChannelSpec, UnknownName, available, select
from .fileinfo import FileInfo, file_info
from .mcapfile import DiskFull, FileExists, NotMcap, RecordingFile
from .player import DEFAULT_NAMESPACE, Player, PlayStats, Refused
from .recorder import Recorder, Stats

__all__ = [
    "DEFAULT_NAMESPACE",
    "ChannelSpec",
    "DiskFull",
    "FileExists",
    "FileInfo",
    "NotMcap",
    "PlayStats",
    "Player",
    "Recorder",
    "RecordingFile",
    "Refused",
    "Stats",
    "UnknownName",
    "available",
    "file_info",
    "select",
]
