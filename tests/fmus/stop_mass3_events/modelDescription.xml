<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription
  fmiVersion="3.0"
  modelName="StopMass3Events"
  instantiationToken="{0c5e1a52-7d43-4b1e-8f6a-93d2a1b7c4e8}"
  description="StopMass (tests/fmus/stop_mass) as an FMI 3.0 Model Exchange FMU with a time event, a kick of the velocity at t = 0.2505 s (test fixture of the FMI 3.0 Model Exchange support)"
  generationTool="hand-written (mtn-fmu tests/fmus/stop_mass3)"
  variableNamingConvention="structured">

  <ModelExchange modelIdentifier="StopMass3Events" canGetAndSetFMUState="false"
    canSerializeFMUState="false" providesDirectionalDerivatives="false"
    needsCompletedIntegratorStep="true"/>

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
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous" description="Simulation time" unit="s"/>
    <Float64 name="u" valueReference="1" causality="input" variability="continuous" description="Force command (held over each step)" unit="N" start="0"/>
    <Float64 name="x" valueReference="2" causality="output" variability="continuous" initial="calculated" description="Position of the mass" unit="m"/>
    <Float64 name="v" valueReference="3" causality="output" variability="continuous" initial="calculated" description="Velocity of the mass" unit="m/s" derivative="2"/>
    <Float64 name="f" valueReference="4" causality="output" variability="continuous" initial="calculated" description="Actuator force" unit="N"/>
    <Float64 name="contact" valueReference="5" causality="output" variability="discrete" initial="calculated" description="1 while the mass rests against the stop"/>
    <Float64 name="m" valueReference="6" causality="parameter" variability="fixed" description="Mass" unit="kg" start="1"/>
    <Float64 name="k" valueReference="7" causality="parameter" variability="fixed" description="Spring stiffness" unit="N/m" start="10"/>
    <Float64 name="c" valueReference="8" causality="parameter" variability="fixed" description="Damping" unit="N.s/m" start="1"/>
    <Float64 name="tau" valueReference="9" causality="parameter" variability="fixed" description="Actuator time constant (small: stiff)" unit="s" start="0.01"/>
    <Float64 name="x_stop" valueReference="10" causality="parameter" variability="fixed" description="Position of the hard stop" unit="m" start="0.1"/>
    <Float64 name="e" valueReference="11" causality="parameter" variability="fixed" description="Coefficient of restitution at the stop" start="0.5"/>
    <Float64 name="v_stick" valueReference="12" causality="parameter" variability="fixed" description="Below this speed the mass sticks at the stop" unit="m/s" start="1e-3"/>
    <Float64 name="x0" valueReference="13" causality="parameter" variability="fixed" description="Initial position" unit="m" start="0"/>
    <Float64 name="z" valueReference="14" causality="local" variability="continuous" initial="calculated" description="Event indicator: x_stop - x free, f - k x_stop in contact"/>
    <Float64 name="der(v)" valueReference="100" causality="local" variability="continuous" initial="calculated" description="Acceleration" unit="m/s2" derivative="3"/>
    <Float64 name="der(f)" valueReference="101" causality="local" variability="continuous" initial="calculated" description="Rate of the actuator force" unit="N/s" derivative="4"/>
  </ModelVariables>

  <ModelStructure>
    <Output valueReference="2" dependencies=""/>
    <Output valueReference="3" dependencies=""/>
    <Output valueReference="4" dependencies=""/>
    <Output valueReference="5" dependencies=""/>
    <ContinuousStateDerivative valueReference="3" dependencies=""/>
    <ContinuousStateDerivative valueReference="100" dependencies=""/>
    <ContinuousStateDerivative valueReference="101" dependencies="1"/>
    <InitialUnknown valueReference="2" dependencies="13"/>
    <InitialUnknown valueReference="3" dependencies=""/>
    <InitialUnknown valueReference="4" dependencies=""/>
    <InitialUnknown valueReference="5" dependencies=""/>
    <InitialUnknown valueReference="100" dependencies=""/>
    <InitialUnknown valueReference="101" dependencies="1"/>
    <EventIndicator valueReference="14" dependencies=""/>
  </ModelStructure>
</fmiModelDescription>
