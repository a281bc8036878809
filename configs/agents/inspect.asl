// inspect, the inspection station (station inspect): a force test (testStart, testDone, forceN in N).
station(inspect).

+!forceTest <- setOutput(testStart, true); .wait({+testDone}); ?forceN(F); setOutput(testStart, false);
    .print("detent force ", F, " N").
