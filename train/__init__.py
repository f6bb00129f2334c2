"""Learning tools (need the ``train`` extra: stable-baselines3, torch, tensorboard).

- :mod:`.trainer`: ``awesomedog train gait|residual`` on ``AwesomeDog/Walk-v0`` (PPO or SAC,
  hyperparameters in ``configs/<task>_<algo>.json``);
- :mod:`.gaits`: :class:`~.gaits.LearnedGait`, :class:`~.gaits.ResidualGait` and
  :func:`~.gaits.load_gait`, drop-in replacements for the scripted gait;
- :mod:`.loading`: :func:`~.loading.load_sb3_policy` for agents trained on the parkour envs;
- :mod:`.evaluate`: command-tracking metrics against the scripted gait on the same seeds;
- :mod:`.policies`: a policy from a spec (``expert``, ``expert:gait=PATH``, ``scripted``, a model path),
  for ``evaluate``, ``compare`` and the suites;
- :mod:`.suite_eval`, :mod:`.suite_results`, :mod:`.suite_cli`: ``awesomedog evaluate --suite``, courses
  of suites in parallel processes or on Ray, records written as they finish, resume;
- :mod:`.compare`: ``awesomedog compare POLICY...`` (one table, bar chart, learning curves);
- :mod:`.metadata`: the metadata stored inside a saved model and clear loading errors;
- :mod:`.cli`: the ``train`` and ``compare`` sub-commands.
"""
