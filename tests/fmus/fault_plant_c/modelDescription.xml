<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription
  fmiVersion="2.0"
  modelName="FaultPlantC"
  guid="{7f3c2a10-5b6e-4d1a-9c8f-2e4b6d8a0c15}"
  description="ServoPlantC that fails on purpose (fault_mode, fault_time): test fixture of the fault handling; input held over each step, RK4 with sub-steps of at most 1e-5 s)"
  generationTool="hand-written (mtn-fmu tests/fmus/fault_plant_c)"
  variableNamingConvention="flat"
  numberOfEventIndicators="0">

  <CoSimulation
    modelIdentifier="FaultPlantC"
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
    <Unit name="1">
      <BaseUnit/>
    </Unit>
    <Unit name="s">
      <BaseUnit s="1"/>
    </Unit>
    <Unit name="m">
      <BaseUnit m="1"/>
    </Unit>
    <Unit name="m/s">
      <BaseUnit m="1" s="-1"/>
    </Unit>
    <Unit name="m/s2">
      <BaseUnit m="1" s="-2"/>
    </Unit>
    <Unit name="kg">
      <BaseUnit kg="1"/>
    </Unit>
    <Unit name="N/m">
      <BaseUnit kg="1" s="-2"/>
    </Unit>
    <Unit name="N.s/m">
      <BaseUnit kg="1" s="-1"/>
    </Unit>
    <Unit name="m2">
      <BaseUnit m="2"/>
    </Unit>
    <Unit name="m3">
      <BaseUnit m="3"/>
    </Unit>
    <Unit name="Pa">
      <BaseUnit kg="1" m="-1" s="-2"/>
    </Unit>
    <Unit name="m3/(s.Pa)">
      <BaseUnit kg="-1" m="4" s="1"/>
    </Unit>
    <Unit name="m3/s">
      <BaseUnit m="3" s="-1"/>
    </Unit>
  </UnitDefinitions>

  <LogCategories>
    <Category name="logEvents" description="Mode changes and other events"/>
    <Category name="logStatusError" description="Messages with status fmi2Error"/>
    <Category name="logAll" description="All of the above"/>
  </LogCategories>

  <DefaultExperiment startTime="0" stopTime="1" stepSize="1e-4"/>

  <ModelVariables>
    <!-- index 1 -->
    <ScalarVariable name="time" valueReference="0" causality="independent" variability="continuous"
      description="Simulation time">
      <Real unit="s"/>
    </ScalarVariable>
    <!-- index 2 -->
    <ScalarVariable name="valve_cmd" valueReference="1" causality="input" variability="continuous"
      description="Servo-valve command u, held constant over each communication step">
      <Real unit="1" start="0"/>
    </ScalarVariable>
    <!-- index 3 -->
    <ScalarVariable name="piston_pos" valueReference="2" causality="output" variability="continuous"
      initial="calculated" description="Piston position x1">
      <Real unit="m"/>
    </ScalarVariable>
    <!-- index 4 -->
    <ScalarVariable name="piston_vel" valueReference="3" causality="output" variability="continuous"
      initial="calculated" description="Piston velocity x2">
      <Real unit="m/s"/>
    </ScalarVariable>
    <!-- index 5 -->
    <ScalarVariable name="force_term" valueReference="4" causality="output" variability="continuous"
      initial="calculated" description="Third state x3 (hydraulic force per unit mass)">
      <Real unit="m/s2"/>
    </ScalarVariable>
    <!-- index 6 -->
    <ScalarVariable name="m" valueReference="5" causality="parameter" variability="fixed"
      initial="exact" description="Load mass">
      <Real unit="kg" start="38"/>
    </ScalarVariable>
    <!-- index 7 -->
    <ScalarVariable name="k_s" valueReference="6" causality="parameter" variability="fixed"
      initial="exact" description="Spring coefficient">
      <Real unit="N/m" start="1.425e4"/>
    </ScalarVariable>
    <!-- index 8 -->
    <ScalarVariable name="c" valueReference="7" causality="parameter" variability="fixed"
      initial="exact" description="Damping coefficient">
      <Real unit="N.s/m" start="1.425e3"/>
    </ScalarVariable>
    <!-- index 9 -->
    <ScalarVariable name="V_t" valueReference="8" causality="parameter" variability="fixed"
      initial="exact" description="Total cylinder volume">
      <Real unit="m3" start="5.6e-5"/>
    </ScalarVariable>
    <!-- index 10 -->
    <ScalarVariable name="beta_e" valueReference="9" causality="parameter" variability="fixed"
      initial="exact" description="Effective bulk modulus of the fluid">
      <Real unit="Pa" start="600e6"/>
    </ScalarVariable>
    <!-- index 11 -->
    <ScalarVariable name="omega" valueReference="10" causality="parameter" variability="fixed"
      initial="exact" description="Effective piston area">
      <Real unit="m2" start="2.8e-4"/>
    </ScalarVariable>
    <!-- index 12 -->
    <ScalarVariable name="C_t" valueReference="11" causality="parameter" variability="fixed"
      initial="exact"
      description="Total leakage coefficient (enters f22 = 4 beta_e C_t/(V_t m) as printed in the paper)">
      <Real unit="m3/(s.Pa)" start="4e-13"/>
    </ScalarVariable>
    <!-- index 13 -->
    <ScalarVariable name="chi" valueReference="12" causality="parameter" variability="fixed"
      initial="exact" description="Servo-valve conversion ratio (valve command to flow)">
      <Real unit="m3/s" start="1e-2"/>
    </ScalarVariable>
    <!-- index 14 -->
    <ScalarVariable name="x1_0" valueReference="13" causality="parameter" variability="fixed"
      initial="exact" description="Initial piston position">
      <Real unit="m" start="0"/>
    </ScalarVariable>
    <!-- index 15 -->
    <ScalarVariable name="x2_0" valueReference="14" causality="parameter" variability="fixed"
      initial="exact" description="Initial piston velocity">
      <Real unit="m/s" start="0"/>
    </ScalarVariable>
    <!-- index 16 -->
    <ScalarVariable name="x3_0" valueReference="15" causality="parameter" variability="fixed"
      initial="exact" description="Initial value of the third state">
      <Real unit="m/s2" start="0"/>
    </ScalarVariable>
    <!-- index 17 -->
    <ScalarVariable name="fault_mode" valueReference="16" causality="parameter" variability="fixed"
      initial="exact" description="0 none, 1 fmi2Error, 2 NaN outputs, 3 abort, 4 segfault, 5 hang">
      <Real start="0"/>
    </ScalarVariable>
    <!-- index 18 -->
    <ScalarVariable name="fault_time" valueReference="17" causality="parameter" variability="fixed"
      initial="exact" description="The communication time from which the fault happens">
      <Real unit="s" start="0"/>
    </ScalarVariable>
  </ModelVariables>

  <ModelStructure>
    <Outputs>
      <!-- no direct feedthrough: valve_cmd only acts through the held step -->
      <Unknown index="3" dependencies=""/>
      <Unknown index="4" dependencies=""/>
      <Unknown index="5" dependencies=""/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="3" dependencies="14"/>
      <Unknown index="4" dependencies="15"/>
      <Unknown index="5" dependencies="16"/>
    </InitialUnknowns>
  </ModelStructure>

</fmiModelDescription>
