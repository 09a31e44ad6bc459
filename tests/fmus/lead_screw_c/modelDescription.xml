<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription
  fmiVersion="2.0"
  modelName="LeadScrewC"
  guid="{5a3e9c20-1b7d-4f68-a2c4-9e0b7d6f1a35}"
  description="Stage on a lead screw driven by a DC motor, Coulomb friction, no end stops (a test fixture), hand-written in C"
  author="mtn-fmu tests (tests/fmus/lead_screw_c)"
  version="1.0"
  generationTool="hand-written"
  variableNamingConvention="flat"
  numberOfEventIndicators="0">

  <CoSimulation
    modelIdentifier="LeadScrewC"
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

  <LogCategories>
    <Category name="logEvents" description="Mode changes and other events"/>
    <Category name="logStatusWarning" description="Messages with status fmi2Warning"/>
    <Category name="logStatusDiscard" description="Messages with status fmi2Discard (refused steps)"/>
    <Category name="logStatusError" description="Messages with status fmi2Error"/>
    <Category name="logStatusFatal" description="Messages with status fmi2Fatal"/>
    <Category name="logAll" description="All of the above"/>
  </LogCategories>

  <DefaultExperiment startTime="0" stopTime="10" stepSize="0.001"/>

  <ModelVariables>
    <!-- index 1 -->
    <ScalarVariable name="time" valueReference="0" causality="independent" variability="continuous"
      description="Simulation time">
      <Real/>
    </ScalarVariable>
    <!-- index 2 -->
    <ScalarVariable name="voltage" valueReference="1" causality="input" variability="continuous"
      description="Motor voltage, held over each step">
      <Real start="0"/>
    </ScalarVariable>
    <!-- index 3 -->
    <ScalarVariable name="position" valueReference="2" causality="output" variability="continuous" initial="calculated"
      description="Stage position x1 (m)">
      <Real/>
    </ScalarVariable>
    <!-- index 4 -->
    <ScalarVariable name="velocity" valueReference="3" causality="output" variability="continuous" initial="calculated"
      description="Stage velocity x2 (m/s)">
      <Real/>
    </ScalarVariable>
    <!-- index 5 -->
    <ScalarVariable name="current" valueReference="4" causality="output" variability="continuous" initial="calculated"
      description="Motor current x3 (A)">
      <Real/>
    </ScalarVariable>
    <!-- index 6 -->
    <ScalarVariable name="mass" valueReference="5" causality="parameter" variability="fixed" initial="exact">
      <Real start="5"/>
    </ScalarVariable>
    <!-- index 7 -->
    <ScalarVariable name="ratio" valueReference="6" causality="parameter" variability="fixed" initial="exact">
      <Real start="7.957747e-4"/>
    </ScalarVariable>
    <!-- index 8 -->
    <ScalarVariable name="k_t" valueReference="7" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.1"/>
    </ScalarVariable>
    <!-- index 9 -->
    <ScalarVariable name="R" valueReference="8" causality="parameter" variability="fixed" initial="exact">
      <Real start="1"/>
    </ScalarVariable>
    <!-- index 10 -->
    <ScalarVariable name="L" valueReference="9" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.001"/>
    </ScalarVariable>
    <!-- index 11 -->
    <ScalarVariable name="b" valueReference="10" causality="parameter" variability="fixed" initial="exact">
      <Real start="50"/>
    </ScalarVariable>
    <!-- index 12 -->
    <ScalarVariable name="F_c" valueReference="11" causality="parameter" variability="fixed" initial="exact">
      <Real start="20"/>
    </ScalarVariable>
    <!-- index 13 -->
    <ScalarVariable name="v_c" valueReference="12" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.001"/>
    </ScalarVariable>
    <!-- index 14 -->
    <ScalarVariable name="position_0" valueReference="13" causality="parameter" variability="fixed" initial="exact">
      <Real start="0"/>
    </ScalarVariable>
    <!-- index 15 -->
    <ScalarVariable name="velocity_0" valueReference="14" causality="parameter" variability="fixed" initial="exact">
      <Real start="0"/>
    </ScalarVariable>
    <!-- index 16 -->
    <ScalarVariable name="current_0" valueReference="15" causality="parameter" variability="fixed" initial="exact">
      <Real start="0"/>
    </ScalarVariable>
  </ModelVariables>

  <ModelStructure>
    <Outputs>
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
