"""From a test-drive log to a vehicle model: the log's reader (:mod:`~tmdopt.identification.log`) and output-only
identification of the vehicle and the road with intervals (:mod:`~tmdopt.identification.spectral`)."""

from tmdopt.identification.log import DriveLog, drive_log, load_log
from tmdopt.identification.spectral import Identification, identify, identify_many

__all__ = ["DriveLog", "Identification", "drive_log", "identify", "identify_many", "load_log"]
