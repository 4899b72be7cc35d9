"""From a test-drive log to a vehicle model: the log's reader (:mod:`~tmdopt.identification.log`), output-only
identification of the vehicle and the road with intervals (:mod:`~tmdopt.identification.spectral`), and
identification with a measured road (:mod:`~tmdopt.identification.measured_road`)."""

from tmdopt.identification.log import DriveLog, drive_log, load_log
from tmdopt.identification.measured_road import identify_with_road
from tmdopt.identification.spectral import Identification, identify, identify_many

__all__ = ["DriveLog", "Identification", "drive_log", "identify", "identify_many", "identify_with_road", "load_log"]
