"""uvms: task-priority control for underwater vehicle-manipulator systems (I-AUVs).

Submodules:
    uvms.icat   the iCAT prioritised solver (regularised pseudo-inverse, bells, levels, hierarchies)
    uvms.sim    kinematic mission simulation, stepped from Python
    uvms.cli    the ``uvmsctl`` command line
"""

__version__ = "0.1.0"
