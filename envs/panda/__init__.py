"""The Franka Panda on MuJoCo: ``forcetrack/PandaWall-v0`` (needs the ``panda`` extra).

What is specific to this plant lives here: the model loader (``model``), the table's contact
(``surface``), the plant's keywords (``plant``), the task (``task``), the observation layout
(``observation``), the env (``env``) and its native vector env (``vector``). ``observation`` and
``task`` import neither MuJoCo nor the assets: controllers read them as configuration.
"""
