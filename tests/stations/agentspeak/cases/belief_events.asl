// +b, -b, -+b in a body: each handler runs before the next formula (Jason's same-focus
// belief events); the -y(1) of -+y(2) is a new intention's, +y(2) this one's.
// Expected output: Jason 3.3.2's
!start.
+!start <- +x(1); +x(1); -x(1); -x(1); -+y(1); -+y(2); .print("done").
+x(N) <- .print("+x(", N, ")").
-x(N) <- .print("-x(", N, ")").
+y(N) <- .print("+y(", N, ")").
-y(N) <- .print("-y(", N, ")").
