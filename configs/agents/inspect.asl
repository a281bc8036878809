// inspect, the inspection station (station inspect): the transfer line's stop (palletCall, gateRelease,
// palletPresent) with the pallet fixture's clamp, a force test (forceN in N: the hinge's detent) and a
// vision test (visionParts([...]), visionAtt([att(A,B), ...]), visionOk).
station(inspect).

+!getPallet <- command(stop, call); command(palletClamp, close); .print("pallet clamped at inspect").
+!sendPallet <- command(palletClamp, open); command(stop, release); .print("pallet released from inspect").
+!forceTest <- command(forceTest, run); ?forceN(F); .print("detent force ", F, " N").
+!visionTest <- command(vision, run); ?visionAtt(L); .print("vision: ", L).
