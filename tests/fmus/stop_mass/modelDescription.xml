<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription
  fmiVersion="2.0"
  modelName="StopMass"
  guid="{0c5e1a52-7d43-4b1e-8f6a-93d2a1b7c4e8}"
  description="A mass on a spring, driven through an actuator lag, against a hard stop (test fixture: Model Exchange and Co-Simulation of one model; a state event; stiff with a small tau)"
  generationTool="hand-written (mtn-fmu tests/fmus/stop_mass)"
  variableNamingConvention="structured"
  numberOfEventIndicators="1">

  <ModelExchange modelIdentifier="StopMass" canNotUseMemoryManagementFunctions="false"
    canGetAndSetFMUstate="false" canSerializeFMUstate="false"
    providesDirectionalDerivative="false" completedIntegratorStepNotNeeded="true">
    <SourceFiles><File name="model.c"/></SourceFiles>
  </ModelExchange>

  <CoSimulation modelIdentifier="StopMass" needsExecutionTool="false"
    canHandleVariableCommunicationStepSize="true" canInterpolateInputs="false"
    maxOutputDerivativeOrder="0" canRunAsynchronuously="false"
    canBeInstantiatedOnlyOncePerProcess="false" canNotUseMemoryManagementFunctions="false"
    canGetAndSetFMUstate="false" canSerializeFMUstate="false"
    providesDirectionalDerivative="false">
    <SourceFiles><File name="model.c"/></SourceFiles>
  </CoSimulation>

  <UnitDefinitions>
    <Unit name="s"><BaseUnit s="1"/></Unit>
    <Unit name="m"><BaseUnit m="1"/></Unit>
    <Unit name="m/s"><BaseUnit m="1" s="-1"/></Unit>
    <Unit name="m/s2"><BaseUnit m="1" s="-2"/></Unit>
    <Unit name="N"><BaseUnit kg="1" m="1" s="-2"/></Unit>
    <Unit name="N/s"><BaseUnit kg="1" m="1" s="-3"/></Unit>
    <Unit name="N/m"><BaseUnit kg="1" s="-2"/></Unit>
    <Unit name="N.s/m"><BaseUnit kg="1" s="-1"/></Unit>
    <Unit name="kg"><BaseUnit kg="1"/></Unit>
  </UnitDefinitions>

  <DefaultExperiment startTime="0" stopTime="5" stepSize="1e-3"/>

  <ModelVariables>
    <!-- 1 --><ScalarVariable name="time" valueReference="0" causality="independent" variability="continuous" description="Simulation time"><Real unit="s"/></ScalarVariable>
    <!-- 2 --><ScalarVariable name="u" valueReference="1" causality="input" variability="continuous" description="Force command (held over each step)"><Real unit="N" start="0"/></ScalarVariable>
    <!-- 3 --><ScalarVariable name="x" valueReference="2" causality="output" variability="continuous" initial="calculated" description="Position of the mass"><Real unit="m"/></ScalarVariable>
    <!-- 4 --><ScalarVariable name="v" valueReference="3" causality="output" variability="continuous" initial="calculated" description="Velocity of the mass"><Real unit="m/s" derivative="3"/></ScalarVariable>
    <!-- 5 --><ScalarVariable name="f" valueReference="4" causality="output" variability="continuous" initial="calculated" description="Actuator force"><Real unit="N"/></ScalarVariable>
    <!-- 6 --><ScalarVariable name="contact" valueReference="5" causality="output" variability="discrete" initial="calculated" description="1 while the mass rests against the stop"><Real/></ScalarVariable>
    <!-- 7 --><ScalarVariable name="m" valueReference="6" causality="parameter" variability="fixed" initial="exact" description="Mass"><Real unit="kg" start="1"/></ScalarVariable>
    <!-- 8 --><ScalarVariable name="k" valueReference="7" causality="parameter" variability="fixed" initial="exact" description="Spring stiffness"><Real unit="N/m" start="10"/></ScalarVariable>
    <!-- 9 --><ScalarVariable name="c" valueReference="8" causality="parameter" variability="fixed" initial="exact" description="Damping"><Real unit="N.s/m" start="1"/></ScalarVariable>
    <!-- 10 --><ScalarVariable name="tau" valueReference="9" causality="parameter" variability="fixed" initial="exact" description="Actuator time constant (small: stiff)"><Real unit="s" start="0.01"/></ScalarVariable>
    <!-- 11 --><ScalarVariable name="x_stop" valueReference="10" causality="parameter" variability="fixed" initial="exact" description="Position of the hard stop"><Real unit="m" start="0.1"/></ScalarVariable>
    <!-- 12 --><ScalarVariable name="e" valueReference="11" causality="parameter" variability="fixed" initial="exact" description="Coefficient of restitution at the stop"><Real start="0.5"/></ScalarVariable>
    <!-- 13 --><ScalarVariable name="v_stick" valueReference="12" causality="parameter" variability="fixed" initial="exact" description="Below this speed the mass sticks at the stop"><Real unit="m/s" start="1e-3"/></ScalarVariable>
    <!-- 14 --><ScalarVariable name="x0" valueReference="13" causality="parameter" variability="fixed" initial="exact" description="Initial position"><Real unit="m" start="0"/></ScalarVariable>
    <!-- 15 --><ScalarVariable name="der(v)" valueReference="100" causality="local" variability="continuous" initial="calculated" description="Acceleration"><Real unit="m/s2" derivative="4"/></ScalarVariable>
    <!-- 16 --><ScalarVariable name="der(f)" valueReference="101" causality="local" variability="continuous" initial="calculated" description="Rate of the actuator force"><Real unit="N/s" derivative="5"/></ScalarVariable>
  </ModelVariables>

  <ModelStructure>
    <Outputs>
      <Unknown index="3" dependencies=""/>
      <Unknown index="4" dependencies=""/>
      <Unknown index="5" dependencies=""/>
      <Unknown index="6" dependencies=""/>
    </Outputs>
    <Derivatives>
      <Unknown index="4" dependencies=""/>
      <Unknown index="15" dependencies=""/>
      <Unknown index="16" dependencies="2"/>
    </Derivatives>
    <InitialUnknowns>
      <Unknown index="3" dependencies="14"/>
      <Unknown index="4" dependencies=""/>
      <Unknown index="5" dependencies=""/>
      <Unknown index="6" dependencies=""/>
      <Unknown index="15" dependencies=""/>
      <Unknown index="16" dependencies="2"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
