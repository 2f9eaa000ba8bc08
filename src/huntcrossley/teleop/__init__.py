"""The teleoperation testbed: components that pass packets, and the drivers that run them.

Sections V-VI of the paper as components with explicit inputs and outputs (docs/teleoperation.md):

- :mod:`~huntcrossley.teleop.operator`: the user's force on the master (scripted or recorded);
- :mod:`~huntcrossley.teleop.master`: the master device, its Smith-predictor model and the
  parameter hand-over;
- :mod:`~huntcrossley.teleop.channel`: channels as data (schedules of arrival or loss per packet)
  drawn from seeded models;
- :mod:`~huntcrossley.teleop.follower`: the follower device, its controller and its estimator
  (GuAPE, or any registered estimator under a baseline controller);
- :mod:`~huntcrossley.teleop.environment`: what the follower touches, and how to add one;
- :mod:`~huntcrossley.teleop.packets`, :mod:`~huntcrossley.teleop.signals`: the packets and the
  per-period record;
- :mod:`~huntcrossley.teleop.setup`, :mod:`~huntcrossley.teleop.settings`: the settings
  (:class:`TeleopSetup`) and the components they are composed of, each taken by one part;
- :mod:`~huntcrossley.teleop.loop`: the compiled offline driver (:func:`simulate_teleop`) and a
  stepwise one that calls the same steps from Python.
"""

import importlib

#: public name -> the module that defines it (imported when first used, so that the scenario
#: settings can import the channel and environment modules without importing the loop)
_WHERE = {
    "ChannelModel": "channel", "Schedule": "channel", "read_delay_trace": "channel",
    "ContactEnvironment": "environment", "Environment": "environment",
    "environment_kernel": "environment", "Follower": "follower", "Master": "master",
    "Operator": "operator", "COL": "signals", "SIGNALS": "signals", "TeleopRun": "loop",
    "build_estimator": "follower", "prior_model": "master", "channels_for": "loop",
    "simulate_stepwise": "loop", "simulate_teleop": "loop",
    "TELEOP": "setup", "TeleopSetup": "setup", "ChannelSettings": "settings", "Devices": "settings",
    "Estimation": "settings", "OperatorSettings": "settings", "Rendering": "settings",
    "SensorNoise": "settings",
}


def __getattr__(name):
    if name in _WHERE:
        return getattr(importlib.import_module(f"huntcrossley.teleop.{_WHERE[name]}"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = [
    "COL",
    "SIGNALS",
    "TELEOP",
    "ChannelModel",
    "ChannelSettings",
    "ContactEnvironment",
    "Devices",
    "Environment",
    "Estimation",
    "Follower",
    "Master",
    "Operator",
    "OperatorSettings",
    "Rendering",
    "Schedule",
    "SensorNoise",
    "TeleopRun",
    "TeleopSetup",
    "build_estimator",
    "channels_for",
    "environment_kernel",
    "prior_model",
    "read_delay_trace",
    "simulate_stepwise",
    "simulate_teleop",
]
