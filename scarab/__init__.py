"""Scarab: a vectorised discrete element method (DEM) solver and a harness for
verifying DEM codes (YADE, LIGGGHTS) against each other and exact references.

After Solodyankin, Tkach, Shashenko (2003): spheres, fixed planar walls, linear
contact springs, leapfrog integration and an energy balance. SI units throughout.
"""

__version__ = "0.1.0"
