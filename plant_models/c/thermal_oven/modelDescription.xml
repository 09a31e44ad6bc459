<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription
  fmiVersion="2.0"
  modelName="ThermalOven"
  guid="{3c9a1f52-7e0b-4d8e-9b61-2f4a8c0d5e17}"
  description="Electric oven: heating element and chamber as two lumped heat capacities, wall and radiation losses, heater power in [0, P_max], hand-written in C; power held over each step, RK4 on sub-steps of at most 0.05 s"
  author="mtn-fmu plant library (plant_models/c/thermal_oven)"
  version="1.0"
  generationTool="hand-written"
  variableNamingConvention="flat"
  numberOfEventIndicators="0">

  <CoSimulation
    modelIdentifier="ThermalOven"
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
    <Unit name="W"><BaseUnit kg="1" m="2" s="-3"/></Unit>
    <Unit name="degC"><BaseUnit K="1" offset="273.15"/></Unit>
    <Unit name="K"><BaseUnit K="1"/></Unit>
    <Unit name="J/K"><BaseUnit kg="1" m="2" s="-2" K="-1"/></Unit>
    <Unit name="W/K"><BaseUnit kg="1" m="2" s="-3" K="-1"/></Unit>
    <Unit name="m2"><BaseUnit m="2"/></Unit>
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

  <DefaultExperiment startTime="0" stopTime="3000" stepSize="0.5"/>

  <ModelVariables>
    <!-- index 1 -->
    <ScalarVariable name="time" valueReference="0" causality="independent" variability="continuous"
      description="Simulation time">
      <Real unit="s"/>
    </ScalarVariable>
    <!-- index 2 -->
    <ScalarVariable name="power" valueReference="1" causality="input" variability="continuous"
      description="Heater power P, held constant over each communication step; acts clipped to [0, P_max]">
      <Real unit="W" start="0"/>
    </ScalarVariable>
    <!-- index 3 -->
    <ScalarVariable name="temperature" valueReference="2" causality="output" variability="continuous" initial="calculated"
      description="Chamber temperature T (x1)">
      <Real unit="degC"/>
    </ScalarVariable>
    <!-- index 4 -->
    <ScalarVariable name="element_temperature" valueReference="3" causality="output" variability="continuous" initial="calculated"
      description="Heating element temperature T_e (x2)">
      <Real unit="degC"/>
    </ScalarVariable>
    <!-- index 5 -->
    <ScalarVariable name="C" valueReference="4" causality="parameter" variability="fixed" initial="exact"
      description="Heat capacity of the chamber and its load">
      <Real unit="J/K" start="5000"/>
    </ScalarVariable>
    <!-- index 6 -->
    <ScalarVariable name="C_e" valueReference="5" causality="parameter" variability="fixed" initial="exact"
      description="Heat capacity of the heating element">
      <Real unit="J/K" start="2000"/>
    </ScalarVariable>
    <!-- index 7 -->
    <ScalarVariable name="k_e" valueReference="6" causality="parameter" variability="fixed" initial="exact"
      description="Heat transfer coefficient element to chamber">
      <Real unit="W/K" start="40"/>
    </ScalarVariable>
    <!-- index 8 -->
    <ScalarVariable name="k_loss" valueReference="7" causality="parameter" variability="fixed" initial="exact"
      description="Wall loss coefficient chamber to ambient">
      <Real unit="W/K" start="12"/>
    </ScalarVariable>
    <!-- index 9 -->
    <ScalarVariable name="emissivity" valueReference="8" causality="parameter" variability="fixed" initial="exact"
      description="Emissivity of the chamber's outer surface (0 .. 1)">
      <Real unit="1" start="0.8"/>
    </ScalarVariable>
    <!-- index 10 -->
    <ScalarVariable name="area" valueReference="9" causality="parameter" variability="fixed" initial="exact"
      description="Radiating outer surface">
      <Real unit="m2" start="0.5"/>
    </ScalarVariable>
    <!-- index 11 -->
    <ScalarVariable name="P_max" valueReference="10" causality="parameter" variability="fixed" initial="exact"
      description="Largest heater power">
      <Real unit="W" start="2000"/>
    </ScalarVariable>
    <!-- index 12 -->
    <ScalarVariable name="T_amb" valueReference="11" causality="parameter" variability="fixed" initial="exact"
      description="Ambient temperature (any finite value)">
      <Real unit="degC" start="20"/>
    </ScalarVariable>
    <!-- index 13 -->
    <ScalarVariable name="temperature_0" valueReference="12" causality="parameter" variability="fixed" initial="exact"
      description="Initial chamber temperature T (x1)">
      <Real unit="degC" start="20"/>
    </ScalarVariable>
    <!-- index 14 -->
    <ScalarVariable name="element_temperature_0" valueReference="13" causality="parameter" variability="fixed" initial="exact"
      description="Initial heating element temperature T_e (x2)">
      <Real unit="degC" start="20"/>
    </ScalarVariable>
  </ModelVariables>

  <ModelStructure>
    <Outputs>
      <!-- no direct feedthrough: the input only acts through the held step -->
      <Unknown index="3" dependencies=""/>
      <Unknown index="4" dependencies=""/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="3" dependencies="13"/>
      <Unknown index="4" dependencies="14"/>
    </InitialUnknowns>
  </ModelStructure>

</fmiModelDescription>
