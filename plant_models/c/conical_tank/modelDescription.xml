<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription
  fmiVersion="2.0"
  modelName="ConicalTank"
  guid="{51f7c3a9-0d64-4b2e-8e15-c7a2d9b6f384}"
  description="Conical tank with a reversible pump, a constant supply and a free outlet, hand-written in C; pump voltage held over each step, RK4 on sub-steps of at most 1e-3 s"
  author="mtn-fmu plant library (plant_models/c/conical_tank)"
  version="1.0"
  generationTool="hand-written"
  variableNamingConvention="flat"
  numberOfEventIndicators="0">

  <CoSimulation
    modelIdentifier="ConicalTank"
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
    <Unit name="m"><BaseUnit m="1"/></Unit>
    <Unit name="m3/s"><BaseUnit m="3" s="-1"/></Unit>
    <Unit name="m2.5/s"/>
    <Unit name="m3/(s.V)"><BaseUnit kg="-1" m="1" s="2" A="1"/></Unit>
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

  <DefaultExperiment startTime="0" stopTime="200" stepSize="1e-2"/>

  <ModelVariables>
    <!-- index 1 -->
    <ScalarVariable name="time" valueReference="0" causality="independent" variability="continuous"
      description="Simulation time">
      <Real unit="s"/>
    </ScalarVariable>
    <!-- index 2 -->
    <ScalarVariable name="pump_voltage" valueReference="1" causality="input" variability="continuous"
      description="Pump voltage u, held constant over each communication step (negative: the pump empties the tank)">
      <Real unit="V" start="0"/>
    </ScalarVariable>
    <!-- index 3 -->
    <ScalarVariable name="level" valueReference="2" causality="output" variability="continuous" initial="calculated"
      description="Level h above the outlet (x1)">
      <Real unit="m"/>
    </ScalarVariable>
    <!-- index 4 -->
    <ScalarVariable name="pump_flow" valueReference="3" causality="output" variability="continuous" initial="calculated"
      description="Pump flow q into the tank (x2)">
      <Real unit="m3/s"/>
    </ScalarVariable>
    <!-- index 5 -->
    <ScalarVariable name="r_0" valueReference="4" causality="parameter" variability="fixed" initial="exact"
      description="Radius of the tank at the outlet">
      <Real unit="m" start="0.15"/>
    </ScalarVariable>
    <!-- index 6 -->
    <ScalarVariable name="slope" valueReference="5" causality="parameter" variability="fixed" initial="exact"
      description="Radius growth per metre of level">
      <Real unit="1" start="0.15"/>
    </ScalarVariable>
    <!-- index 7 -->
    <ScalarVariable name="c_out" valueReference="6" causality="parameter" variability="fixed" initial="exact"
      description="Outlet coefficient: outflow c_out sqrt(h)">
      <Real unit="m2.5/s" start="0.02"/>
    </ScalarVariable>
    <!-- index 8 -->
    <ScalarVariable name="q_supply" valueReference="7" causality="parameter" variability="fixed" initial="exact"
      description="Constant supply flow (any finite value)">
      <Real unit="m3/s" start="0.01"/>
    </ScalarVariable>
    <!-- index 9 -->
    <ScalarVariable name="K_p" valueReference="8" causality="parameter" variability="fixed" initial="exact"
      description="Pump flow per volt">
      <Real unit="m3/(s.V)" start="2e-3"/>
    </ScalarVariable>
    <!-- index 10 -->
    <ScalarVariable name="tau_p" valueReference="9" causality="parameter" variability="fixed" initial="exact"
      description="Pump time constant">
      <Real unit="s" start="0.5"/>
    </ScalarVariable>
    <!-- index 11 -->
    <ScalarVariable name="level_0" valueReference="10" causality="parameter" variability="fixed" initial="exact"
      description="Initial level h above the outlet (x1)">
      <Real unit="m" start="0.25"/>
    </ScalarVariable>
    <!-- index 12 -->
    <ScalarVariable name="pump_flow_0" valueReference="11" causality="parameter" variability="fixed" initial="exact"
      description="Initial pump flow q into the tank (x2)">
      <Real unit="m3/s" start="0"/>
    </ScalarVariable>
  </ModelVariables>

  <ModelStructure>
    <Outputs>
      <!-- no direct feedthrough: the input only acts through the held step -->
      <Unknown index="3" dependencies=""/>
      <Unknown index="4" dependencies=""/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="3" dependencies="11"/>
      <Unknown index="4" dependencies="12"/>
    </InitialUnknowns>
  </ModelStructure>

</fmiModelDescription>
