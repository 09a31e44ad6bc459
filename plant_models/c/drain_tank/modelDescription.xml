<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription
  fmiVersion="2.0"
  modelName="DrainTank"
  guid="{8d2f6b1e-4a7c-4e93-b0d5-6c1f9e3a7b24}"
  description="Tank filled by a one-sided pump (flow in [0, q_max]) and drained through a free outlet (Torricelli), first order, hand-written in C; pump flow held over each step, RK4 on sub-steps of at most 1 ms"
  author="mtn-fmu plant library (plant_models/c/drain_tank)"
  version="1.0"
  generationTool="hand-written"
  variableNamingConvention="flat"
  numberOfEventIndicators="0">

  <CoSimulation
    modelIdentifier="DrainTank"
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
    <Unit name="m"><BaseUnit m="1"/></Unit>
    <Unit name="m2"><BaseUnit m="2"/></Unit>
    <Unit name="L/s"><BaseUnit m="3" s="-1" factor="0.001"/></Unit>
    <Unit name="m2.5/s"/>
  </UnitDefinitions>

  <LogCategories>
    <Category name="logEvents" description="Mode changes and other events"/>
    <Category name="logStatusWarning" description="Messages with status fmi2Warning"/>
    <Category name="logStatusDiscard" description="Messages with status fmi2Discard (refused steps)"/>
    <Category name="logStatusError" description="Messages with status fmi2Error"/>
    <Category name="logStatusFatal" description="Messages with status fmi2Fatal"/>
    <Category name="logAll" description="All of the above"/>
  </LogCategories>

  <DefaultExperiment startTime="0" stopTime="60" stepSize="0.01"/>

  <ModelVariables>
    <!-- index 1 -->
    <ScalarVariable name="time" valueReference="0" causality="independent" variability="continuous"
      description="Simulation time">
      <Real unit="s"/>
    </ScalarVariable>
    <!-- index 2 -->
    <ScalarVariable name="pump_flow" valueReference="1" causality="input" variability="continuous"
      description="Pump flow, held constant over each communication step; acts clipped to [0, q_max] (the pump cannot run backwards)">
      <Real unit="L/s" start="0"/>
    </ScalarVariable>
    <!-- index 3 -->
    <ScalarVariable name="level" valueReference="2" causality="output" variability="continuous" initial="calculated"
      description="Level h above the outlet (x1)">
      <Real unit="m"/>
    </ScalarVariable>
    <!-- index 4 -->
    <ScalarVariable name="area" valueReference="3" causality="parameter" variability="fixed" initial="exact"
      description="Cross-section of the tank">
      <Real unit="m2" start="0.01"/>
    </ScalarVariable>
    <!-- index 5 -->
    <ScalarVariable name="c_out" valueReference="4" causality="parameter" variability="fixed" initial="exact"
      description="Outlet coefficient a_outlet sqrt(2 g) of Torricelli's law">
      <Real unit="m2.5/s" start="0.002"/>
    </ScalarVariable>
    <!-- index 6 -->
    <ScalarVariable name="q_max" valueReference="5" causality="parameter" variability="fixed" initial="exact"
      description="Largest pump flow">
      <Real unit="L/s" start="2"/>
    </ScalarVariable>
    <!-- index 7 -->
    <ScalarVariable name="level_0" valueReference="6" causality="parameter" variability="fixed" initial="exact"
      description="Initial level h (x1), >= 0">
      <Real unit="m" start="0"/>
    </ScalarVariable>
  </ModelVariables>

  <ModelStructure>
    <Outputs>
      <!-- no direct feedthrough: the input only acts through the held step -->
      <Unknown index="3" dependencies=""/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="3" dependencies="7"/>
    </InitialUnknowns>
  </ModelStructure>

</fmiModelDescription>
