"""blurlib: optical blur and visual looming for monocular obstacle avoidance.

A reproduction, and extension, of "Monocular Vision, Optical Blur and Visual Looming as a
Basis for Mobile Robot Obstacle Avoidance". Data flows one way:
``optics -> camera -> estimate -> looming -> filters -> experiment -> plotting``.
"""

from . import optics
from .optics import LENS_4_3MM, LENS_8MM, LENS_25MM, PAPER_LENSES, Camera, Lens, paper_camera

__version__ = "0.1.0"
