// The tool rack of the examples: which grippers it holds, and lending one out.
gripper(gr1, two_finger).
gripper(gr2, two_finger).
gripper(gr3, pneumatic).
inToolRack(gr1).
inToolRack(gr2).
inToolRack(gr3).

free_gripper(Kind, G) :- gripper(G, Kind) & inToolRack(G).

+!lend(G)[source(Arm)] : inToolRack(G)
   <- -inToolRack(G);
      .print("lending ", G, " to ", Arm).
+!lend(G)[source(Arm)]
   <- .print(G, " is not here, ", Arm);
      .fail.
