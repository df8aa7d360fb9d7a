"""mecanav: a four-Mecanum-wheeled robot that tracks paths and avoids obstacles seen by sonars."""

__version__ = "0.1.0"
