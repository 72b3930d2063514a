<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription
  fmiVersion="2.0"
  modelName="TypedEcho"
  guid="{6f1c7c1e-2b8e-4d64-9a57-3c0d2b5e7a11}"
  description="Echoes one variable of every FMI 2.0 type; ends itself at stop_time"
  author="an independent third party (hand-written from the FMI 2.0 standard)"
  version="1.0"
  generationTool="hand-written"
  variableNamingConvention="flat"
  numberOfEventIndicators="0">

  <CoSimulation
    modelIdentifier="TypedEcho"
    canHandleVariableCommunicationStepSize="true"
    canGetAndSetFMUstate="true"
    canSerializeFMUstate="true">
    <SourceFiles>
      <File name="typed_echo.c"/>
    </SourceFiles>
  </CoSimulation>

  <UnitDefinitions>
    <Unit name="m"><BaseUnit m="1"/></Unit>
    <Unit name="s"><BaseUnit s="1"/></Unit>
  </UnitDefinitions>

  <TypeDefinitions>
    <SimpleType name="Mode">
      <Enumeration>
        <Item name="off" value="1"/>
        <Item name="on" value="2"/>
        <Item name="boost" value="3"/>
      </Enumeration>
    </SimpleType>
  </TypeDefinitions>

  <LogCategories>
    <Category name="logStatusWarning"/>
    <Category name="logStatusDiscard"/>
    <Category name="logStatusError"/>
    <Category name="logAll"/>
  </LogCategories>

  <DefaultExperiment startTime="0" stopTime="1" stepSize="0.01"/>

  <ModelVariables>
    <!-- 1 --><ScalarVariable name="u" valueReference="0" causality="input" variability="continuous" description="input">
      <Real unit="m" start="0"/></ScalarVariable>
    <!-- 2 --><ScalarVariable name="bias" valueReference="1" causality="input" variability="continuous" description="input added to y">
      <Real unit="m" start="0.25"/></ScalarVariable>
    <!-- 3 --><ScalarVariable name="gain" valueReference="2" causality="parameter" variability="fixed" initial="exact" description="factor of u in y">
      <Real start="2.0"/></ScalarVariable>
    <!-- 4 --><ScalarVariable name="stop_time" valueReference="3" causality="parameter" variability="fixed" initial="exact" description="fmi2DoStep at t &gt;= stop_time returns fmi2Discard with fmi2Terminated">
      <Real unit="s" start="{STOP_TIME}"/></ScalarVariable>
    <!-- 5 --><ScalarVariable name="y" valueReference="4" causality="output" variability="continuous" initial="calculated" description="gain*u + bias">
      <Real unit="m"/></ScalarVariable>
    <!-- 6 --><ScalarVariable name="v" valueReference="5" causality="input" variability="continuous">
      <Real start="0"/></ScalarVariable>
    <!-- 7 --><ScalarVariable name="w" valueReference="6" causality="output" variability="continuous" initial="calculated" description="v">
      <Real/></ScalarVariable>
    <!-- 8 --><ScalarVariable name="n_in" valueReference="0" causality="input" variability="discrete">
      <Integer start="0"/></ScalarVariable>
    <!-- 9 --><ScalarVariable name="n_out" valueReference="1" causality="output" variability="discrete" initial="calculated" description="n_in + 1">
      <Integer/></ScalarVariable>
    <!-- 10 --><ScalarVariable name="steps" valueReference="2" causality="output" variability="discrete" initial="calculated" description="fmi2DoStep calls completed since initialisation">
      <Integer/></ScalarVariable>
    <!-- 11 --><ScalarVariable name="b_in" valueReference="0" causality="input" variability="discrete">
      <Boolean start="false"/></ScalarVariable>
    <!-- 12 --><ScalarVariable name="b_out" valueReference="1" causality="output" variability="discrete" initial="calculated" description="not b_in">
      <Boolean/></ScalarVariable>
    <!-- 13 --><ScalarVariable name="s_in" valueReference="0" causality="input" variability="discrete" description="at most 255 characters">
      <String start="none"/></ScalarVariable>
    <!-- 14 --><ScalarVariable name="s_out" valueReference="1" causality="output" variability="discrete" initial="calculated" description="&quot;echo:&quot; + s_in">
      <String/></ScalarVariable>
    <!-- 15 --><ScalarVariable name="mode_in" valueReference="3" causality="input" variability="discrete">
      <Enumeration declaredType="Mode" start="1"/></ScalarVariable>
    <!-- 16 --><ScalarVariable name="mode_out" valueReference="4" causality="output" variability="discrete" initial="calculated" description="((mode_in - 1 + steps) mod 3) + 1">
      <Enumeration declaredType="Mode"/></ScalarVariable>
  </ModelVariables>

  <ModelStructure>
    <Outputs>
      <Unknown index="5" dependencies="1 2"/>
      <Unknown index="7" dependencies="6"/>
      <Unknown index="9" dependencies="8"/>
      <Unknown index="10" dependencies=""/>
      <Unknown index="12" dependencies="11"/>
      <Unknown index="14" dependencies="13"/>
      <Unknown index="16" dependencies="15"/>
    </Outputs>
    <InitialUnknowns>
      <!-- gain is a parameter: listed on purpose, as the Reference-FMUs' BouncingBall lists one -->
      <Unknown index="5" dependencies="1 2 3"/>
      <Unknown index="7" dependencies="6"/>
      <Unknown index="9" dependencies="8"/>
      <Unknown index="10" dependencies=""/>
      <Unknown index="12" dependencies="11"/>
      <Unknown index="14" dependencies="13"/>
      <Unknown index="16" dependencies="15"/>
    </InitialUnknowns>
  </ModelStructure>

</fmiModelDescription>
