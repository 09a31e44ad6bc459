<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription
  fmiVersion="3.0"
  modelName="StopMass3"
  instantiationToken="{5b2f7c90-3e1d-4a8b-9f64-0d7e2c1a9b35}"
  description="A mass on a spring, driven through an actuator lag, against a hard stop: StopMass (tests/fmus/stop_mass) for FMI 3.0, Model Exchange and Co-Simulation of one model (test fixture; a state event; stiff with a small tau)"
  generationTool="hand-written (mtn-fmu tests/fmus/stop_mass3)"
  variableNamingConvention="structured">

  <ModelExchange
    modelIdentifier="StopMass3"
    needsCompletedIntegratorStep="false"
    canGetAndSetFMUState="false"
    canSerializeFMUState="false"
    providesDirectionalDerivatives="false"
    providesAdjointDerivatives="false"/>

  <CoSimulation
    modelIdentifier="StopMass3"
    canHandleVariableCommunicationStepSize="true"
    canGetAndSetFMUState="false"
    canSerializeFMUState="false"
    providesDirectionalDerivatives="false"
    providesAdjointDerivatives="false"
    canReturnEarlyAfterIntermediateUpdate="false"
    hasEventMode="false"/>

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

  <LogCategories>
    <Category name="logEvents" description="Events at the stop"/>
    <Category name="logStatusError" description="Messages with status fmi3Error"/>
  </LogCategories>

  <DefaultExperiment startTime="0" stopTime="5" stepSize="1e-3"/>

  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous" description="Simulation time" unit="s"/>
    <Float64 name="u" valueReference="1" causality="input" variability="continuous" start="0" unit="N" description="Force command (held over each step)"/>
    <Float64 name="x" valueReference="2" causality="output" variability="continuous" initial="calculated" unit="m" description="Position of the mass"/>
    <Float64 name="v" valueReference="3" causality="output" variability="continuous" initial="calculated" unit="m/s" derivative="2" description="Velocity of the mass"/>
    <Float64 name="f" valueReference="4" causality="output" variability="continuous" initial="calculated" unit="N" description="Actuator force"/>
    <Float64 name="contact" valueReference="5" causality="output" variability="discrete" initial="calculated" description="1 while the mass rests against the stop"/>
    <Float64 name="m" valueReference="6" causality="parameter" variability="fixed" start="1" unit="kg" description="Mass"/>
    <Float64 name="k" valueReference="7" causality="parameter" variability="fixed" start="10" unit="N/m" description="Spring stiffness"/>
    <Float64 name="c" valueReference="8" causality="parameter" variability="fixed" start="1" unit="N.s/m" description="Damping"/>
    <Float64 name="tau" valueReference="9" causality="parameter" variability="fixed" start="0.01" unit="s" description="Actuator time constant (small: stiff)"/>
    <Float64 name="x_stop" valueReference="10" causality="parameter" variability="fixed" start="0.1" unit="m" description="Position of the hard stop"/>
    <Float64 name="e" valueReference="11" causality="parameter" variability="fixed" start="0.5" description="Coefficient of restitution at the stop"/>
    <Float64 name="v_stick" valueReference="12" causality="parameter" variability="fixed" start="1e-3" unit="m/s" description="Below this speed the mass sticks at the stop"/>
    <Float64 name="x0" valueReference="13" causality="parameter" variability="fixed" start="0" unit="m" description="Initial position"/>
    <Float64 name="der(v)" valueReference="100" causality="local" variability="continuous" initial="calculated" unit="m/s2" derivative="3" description="Acceleration"/>
    <Float64 name="der(f)" valueReference="101" causality="local" variability="continuous" initial="calculated" unit="N/s" derivative="4" description="Rate of the actuator force"/>
    <Float64 name="z" valueReference="102" causality="local" variability="continuous" initial="calculated" description="Event indicator: x_stop - x while free, f - k x_stop in contact"/>
  </ModelVariables>

  <ModelStructure>
    <Output valueReference="2" dependencies=""/>
    <Output valueReference="3" dependencies=""/>
    <Output valueReference="4" dependencies=""/>
    <Output valueReference="5" dependencies=""/>
    <ContinuousStateDerivative valueReference="3"/>
    <ContinuousStateDerivative valueReference="100"/>
    <ContinuousStateDerivative valueReference="101"/>
    <InitialUnknown valueReference="2" dependencies="13"/>
    <InitialUnknown valueReference="3" dependencies=""/>
    <InitialUnknown valueReference="4" dependencies=""/>
    <InitialUnknown valueReference="5" dependencies=""/>
    <InitialUnknown valueReference="100" dependencies=""/>
    <InitialUnknown valueReference="101" dependencies="1"/>
    <EventIndicator valueReference="102"/>
  </ModelStructure>
</fmiModelDescription>
