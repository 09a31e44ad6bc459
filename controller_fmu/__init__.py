"""FMI packaging of the MTN controller, on PythonFMU's runtime, and its native (C99) build.

``controller_fmu.build`` writes the controller's FMU (``mtn_fmu.build`` every FMU of the
project); ``controller_fmu.variables`` is the controller's variable table;
``controller_fmu.slave_base`` the shared slave plumbing, which ``plant_models`` uses too
(``controller_fmu`` never imports ``plant_models``).
"""
