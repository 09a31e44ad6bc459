<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription
  fmiVersion="2.0"
  modelName="GravityArm"
  guid="{8d2e4b17-5a3c-4f90-a6d8-1b7c9e3f0a24}"
  description="Arm lifted against gravity by a geared DC motor through a linkage of angle-dependent ratio, hand-written in C; voltage held over each step, RK4 on sub-steps of at most 5e-5 s"
  author="mtn-fmu plant library (plant_models/c/gravity_arm)"
  version="1.0"
  generationTool="hand-written"
  variableNamingConvention="flat"
  numberOfEventIndicators="0">

  <CoSimulation
    modelIdentifier="GravityArm"
    needsExecutionTool="false"
    canHandleVariableCommunicationStepSize="true"
    canInterpolateInputs="false"
    maxOutputDerivativeOrder="0"
    canRunAsynchronuously="false"
    canBeInstantiatedOnlyOncePerProcess="false"
    canNotUseMemoryManagementFunctions="false"
    canGetAndSetFMUstate="false"
    canSerializeFMUstate="false"
    providesDirectionalDerivative="false">
    <SourceFiles>
      <File name="model.c"/>
    </SourceFiles>
  </CoSimulation>

  <UnitDefinitions>
    <Unit name="s"><BaseUnit s="1"/></Unit>
    <Unit name="V"><BaseUnit kg="1" m="2" s="-3" A="-1"/></Unit>
    <Unit name="A"><BaseUnit A="1"/></Unit>
    <Unit name="rad"><BaseUnit rad="1"/></Unit>
    <Unit name="rad/s"><BaseUnit s="-1" rad="1"/></Unit>
    <Unit name="kg"><BaseUnit kg="1"/></Unit>
    <Unit name="m"><BaseUnit m="1"/></Unit>
    <Unit name="m/s2"><BaseUnit m="1" s="-2"/></Unit>
    <Unit name="kg.m2"><BaseUnit kg="1" m="2"/></Unit>
    <Unit name="N.m.s/rad"><BaseUnit kg="1" m="2" s="-1" rad="-1"/></Unit>
    <Unit name="H"><BaseUnit kg="1" m="2" s="-2" A="-2"/></Unit>
    <Unit name="Ohm"><BaseUnit kg="1" m="2" s="-3" A="-2"/></Unit>
    <Unit name="N.m/A"><BaseUnit kg="1" m="2" s="-2" A="-1"/></Unit>
    <Unit name="1"><BaseUnit /></Unit>
  </UnitDefinitions>

  <LogCategories>
    <Category name="logEvents" description="Mode changes and other events"/>
    <Category name="logStatusWarning" description="Messages with status fmi2Warning"/>
    <Category name="logStatusDiscard" description="Messages with status fmi2Discard (refused steps)"/>
    <Category name="logStatusError" description="Messages with status fmi2Error"/>
    <Category name="logStatusFatal" description="Messages with status fmi2Fatal"/>
    <Category name="logAll" description="All of the above"/>
  </LogCategories>

  <DefaultExperiment startTime="0" stopTime="10" stepSize="1e-3"/>

  <ModelVariables>
    <!-- index 1 -->
    <ScalarVariable name="time" valueReference="0" causality="independent" variability="continuous"
      description="Simulation time">
      <Real unit="s"/>
    </ScalarVariable>
    <!-- index 2 -->
    <ScalarVariable name="voltage" valueReference="1" causality="input" variability="continuous"
      description="Armature voltage V, held constant over each communication step">
      <Real unit="V" start="0"/>
    </ScalarVariable>
    <!-- index 3 -->
    <ScalarVariable name="angle" valueReference="2" causality="output" variability="continuous" initial="calculated"
      description="Arm angle q (x1), 0 hanging down">
      <Real unit="rad"/>
    </ScalarVariable>
    <!-- index 4 -->
    <ScalarVariable name="rate" valueReference="3" causality="output" variability="continuous" initial="calculated"
      description="Arm angular rate dq/dt (x2)">
      <Real unit="rad/s"/>
    </ScalarVariable>
    <!-- index 5 -->
    <ScalarVariable name="current" valueReference="4" causality="output" variability="continuous" initial="calculated"
      description="Armature current i (x3)">
      <Real unit="A"/>
    </ScalarVariable>
    <!-- index 6 -->
    <ScalarVariable name="J" valueReference="5" causality="parameter" variability="fixed" initial="exact"
      description="Inertia of the arm and the reflected motor inertia about the pivot">
      <Real unit="kg.m2" start="0.08"/>
    </ScalarVariable>
    <!-- index 7 -->
    <ScalarVariable name="b" valueReference="6" causality="parameter" variability="fixed" initial="exact"
      description="Viscous friction at the pivot">
      <Real unit="N.m.s/rad" start="0.02"/>
    </ScalarVariable>
    <!-- index 8 -->
    <ScalarVariable name="mass" valueReference="7" causality="parameter" variability="fixed" initial="exact"
      description="Mass of the arm">
      <Real unit="kg" start="1.2"/>
    </ScalarVariable>
    <!-- index 9 -->
    <ScalarVariable name="l_c" valueReference="8" causality="parameter" variability="fixed" initial="exact"
      description="Distance of the arm's centre of mass from the pivot">
      <Real unit="m" start="0.25"/>
    </ScalarVariable>
    <!-- index 10 -->
    <ScalarVariable name="G" valueReference="9" causality="parameter" variability="fixed" initial="exact"
      description="Gravitational acceleration">
      <Real unit="m/s2" start="9.81"/>
    </ScalarVariable>
    <!-- index 11 -->
    <ScalarVariable name="k_t" valueReference="10" causality="parameter" variability="fixed" initial="exact"
      description="Torque constant at the arm at q = 0 (motor constant times gear ratio)">
      <Real unit="N.m/A" start="0.5"/>
    </ScalarVariable>
    <!-- index 12 -->
    <ScalarVariable name="k_var" valueReference="11" causality="parameter" variability="fixed" initial="exact"
      description="Linkage: k(q) = k_t (1 + k_var sin q); below 1">
      <Real unit="1" start="0.4"/>
    </ScalarVariable>
    <!-- index 13 -->
    <ScalarVariable name="R" valueReference="12" causality="parameter" variability="fixed" initial="exact"
      description="Armature resistance">
      <Real unit="Ohm" start="2.5"/>
    </ScalarVariable>
    <!-- index 14 -->
    <ScalarVariable name="L" valueReference="13" causality="parameter" variability="fixed" initial="exact"
      description="Armature inductance">
      <Real unit="H" start="0.05"/>
    </ScalarVariable>
    <!-- index 15 -->
    <ScalarVariable name="angle_0" valueReference="14" causality="parameter" variability="fixed" initial="exact"
      description="Initial arm angle q (x1), 0 hanging down">
      <Real unit="rad" start="0"/>
    </ScalarVariable>
    <!-- index 16 -->
    <ScalarVariable name="rate_0" valueReference="15" causality="parameter" variability="fixed" initial="exact"
      description="Initial arm angular rate dq/dt (x2)">
      <Real unit="rad/s" start="0"/>
    </ScalarVariable>
    <!-- index 17 -->
    <ScalarVariable name="current_0" valueReference="16" causality="parameter" variability="fixed" initial="exact"
      description="Initial armature current i (x3)">
      <Real unit="A" start="0"/>
    </ScalarVariable>
  </ModelVariables>

  <ModelStructure>
    <Outputs>
      <!-- no direct feedthrough: the input only acts through the held step -->
      <Unknown index="3" dependencies=""/>
      <Unknown index="4" dependencies=""/>
      <Unknown index="5" dependencies=""/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="3" dependencies="15"/>
      <Unknown index="4" dependencies="16"/>
      <Unknown index="5" dependencies="17"/>
    </InitialUnknowns>
  </ModelStructure>

</fmiModelDescription>
