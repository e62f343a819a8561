"""
The Fast DDS writer timing of the ``virtual_gyro`` process, unless the user configures Fast DDS.

A reliable Fast DDS writer asks its subscribers for acknowledgements with a heartbeat every 3 s
by default (and with the data, after each 64 KB or so), and a subscriber acknowledges only what
a heartbeat asks for. When a KEEP_ALL history fills (sim mode with backpressure, a recorder that
falls behind for a moment, a lost message to repair), the node waited for the next periodic
heartbeat: 1 to 2 s per hold, 5 of 18 runs of ``bench/node.py``'s recorder held. The package's
profile (:data:`PROFILE_FILE`) sets a 5 ms heartbeat and answers a repair request at once; a
writer with nothing unacknowledged sends no heartbeat, so an idle or best-effort topic costs
nothing more.
"""

import os
from typing import MutableMapping, Optional

#: The package's profile: writer times only, every QoS policy stays the node's.
PROFILE_FILE = os.path.join(os.path.dirname(os.path.abspath(__file__)),
                            'fastdds_writer_timing.xml')
#: The variables that name a profiles file (Fast DDS 2, as in Jazzy; Fast DDS 3).
PROFILES_VARIABLES = ('FASTRTPS_DEFAULT_PROFILES_FILE', 'FASTDDS_DEFAULT_PROFILES_FILE')
#: The files Fast DDS loads from the working directory when no variable names one.
WORKING_DIRECTORY_PROFILES = ('DEFAULT_FASTRTPS_PROFILES.xml', 'DEFAULT_FASTDDS_PROFILES.xml')


def use_writer_timing(environment: MutableMapping[str, str],
                      working_directory: str) -> Optional[str]:
    """
    Point Fast DDS at :data:`PROFILE_FILE`, unless the user's own configuration applies.

    Nothing is set when a profiles file is named or lies in the working directory, or when
    another middleware than Fast DDS is chosen. Called before ``rclpy.init``, which creates the
    process's DDS participant and reads the variable.

    :param environment: the process's environment, changed in place.
    :param working_directory: where Fast DDS would look for a default profiles file.
    :returns: the profile file set, or None when the user's configuration applies.
    """
    if any(environment.get(name) for name in PROFILES_VARIABLES):
        return None
    if any(os.path.isfile(os.path.join(working_directory, name))
           for name in WORKING_DIRECTORY_PROFILES):
        return None
    if not environment.get('RMW_IMPLEMENTATION', 'rmw_fastrtps_cpp').startswith('rmw_fastrtps'):
        return None
    environment[PROFILES_VARIABLES[0]] = PROFILE_FILE
    return PROFILE_FILE
