<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription
  fmiVersion="3.0"
  modelName="ServoPlantC3"
  instantiationToken="{8d0a6c2e-41f7-4b59-9c3e-7f2a5b1d6e04}"
  description="Servo-hydraulic actuator of Sun et al. (2023), eq. (53), hand-written in C for FMI 3.0 (test fixture; ServoPlantC's physics; input held over each step, RK4 with sub-steps of at most 1e-5 s)"
  generationTool="hand-written (mtn-fmu tests/fmus/servo_plant_fmi3)"
  variableNamingConvention="flat">

  <CoSimulation
    modelIdentifier="ServoPlantC3"
    canHandleVariableCommunicationStepSize="true"
    canGetAndSetFMUState="false"
    canSerializeFMUState="false"
    providesDirectionalDerivatives="false"
    providesAdjointDerivatives="false"
    canReturnEarlyAfterIntermediateUpdate="false"
    hasEventMode="false"/>

  <LogCategories>
    <Category name="logEvents" description="Mode changes and other events"/>
    <Category name="logStatusDiscard" description="Messages with status fmi3Discard"/>
    <Category name="logStatusError" description="Messages with status fmi3Error"/>
  </LogCategories>

  <DefaultExperiment startTime="0" stopTime="1" stepSize="1e-4"/>

  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous" description="Simulation time"/>
    <Float64 name="valve_cmd" valueReference="1" causality="input" variability="continuous" start="0" description="Servo-valve command u, held constant over each communication step"/>
    <Float64 name="piston_pos" valueReference="2" causality="output" variability="continuous" initial="calculated" description="Piston position x1"/>
    <Float64 name="piston_vel" valueReference="3" causality="output" variability="continuous" initial="calculated" description="Piston velocity x2"/>
    <Float64 name="force_term" valueReference="4" causality="output" variability="continuous" initial="calculated" description="Third state x3 (hydraulic force per unit mass)"/>
    <Float64 name="m" valueReference="5" causality="parameter" variability="fixed" start="38" description="Load mass"/>
    <Float64 name="k_s" valueReference="6" causality="parameter" variability="fixed" start="1.425e4" description="Spring coefficient"/>
    <Float64 name="c" valueReference="7" causality="parameter" variability="fixed" start="1.425e3" description="Damping coefficient"/>
    <Float64 name="V_t" valueReference="8" causality="parameter" variability="fixed" start="5.6e-5" description="Total cylinder volume"/>
    <Float64 name="beta_e" valueReference="9" causality="parameter" variability="fixed" start="600e6" description="Effective bulk modulus of the fluid"/>
    <Float64 name="omega" valueReference="10" causality="parameter" variability="fixed" start="2.8e-4" description="Effective piston area"/>
    <Float64 name="C_t" valueReference="11" causality="parameter" variability="fixed" start="4e-13" description="Total leakage coefficient"/>
    <Float64 name="chi" valueReference="12" causality="parameter" variability="fixed" start="1e-2" description="Servo-valve gain"/>
    <Float64 name="x1_0" valueReference="13" causality="parameter" variability="fixed" start="0" description="Initial x1"/>
    <Float64 name="x2_0" valueReference="14" causality="parameter" variability="fixed" start="0" description="Initial x2"/>
    <Float64 name="x3_0" valueReference="15" causality="parameter" variability="fixed" start="0" description="Initial x3"/>
    <Float64 name="stop_position" valueReference="16" causality="parameter" variability="fixed" start="1e300" description="The FMU asks to terminate the simulation once |piston_pos| exceeds this"/>
  </ModelVariables>

  <ModelStructure>
    <Output valueReference="2"/>
    <Output valueReference="3"/>
    <Output valueReference="4"/>
    <InitialUnknown valueReference="2"/>
    <InitialUnknown valueReference="3"/>
    <InitialUnknown valueReference="4"/>
  </ModelStructure>
</fmiModelDescription>
