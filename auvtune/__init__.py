"""auvtune: GA tuning of PID loops on a coupled linear model of a biomimetic AUV."""

__version__ = "0.1.0"
