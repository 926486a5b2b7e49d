"""Running a policy on a real robot in real time: the 20 Hz control loop, its timing statistics, the emergency
stop, the operations log (battery changes, repairs, interventions, uptime) and the real-time actor."""
