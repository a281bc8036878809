+fact(N)[source(S)] <- .print("told fact(", N, ") by ", S).
-fact(N)[source(S)] <- .print("untold fact(", N, ") by ", S).
+!greet(M)[source(S)] <- .print(S, " says ", M); .send(S, tell, thanks).
+!long <- .wait(100); .print("long not dropped").
