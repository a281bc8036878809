// a last-formula !g replaces the frame: the stack stays one frame deep
!count(0).
+!count(N) : N < 2000 <- !count(N + 1).
+!count(N) <- .print("counted to ", N).
