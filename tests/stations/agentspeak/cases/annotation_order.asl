// Annotations are a set in Jason's standard order (numbers < strings < lists < literals by
// functor, arguments, arity), as Pred.addAnnot keeps them; [A|T] binds T to the other ones.
// Expected output: Jason 3.3.2's
s(1)[source(zed), b, a].
b(1)[source(bob)[time(3)], x].
p(1)[a, b, source(bob)].
!start.
+!start <-
    .findall(A, s(1)[A], L); .print(L);
    ?s(1)[X]; .print(X);
    .print(p(1)[source(z), b, 2, "s", f(1), a, a]);
    .findall(B, b(1)[B], Lb); .print(Lb);
    ?p(1)[H|T]; .print(H, " ", T);
    ?p(1)[|All]; .print(All);
    for (p(1)[source(S)|R]) { .print("source ", S, " others ", R) };
    +p(1)[new]; .findall(C, p(1)[C], Lp); .print(Lp);
    // several annotation variables: subsets of distinct annotations, in order (as Jason)
    .findall(pair(X1,Y1), s(1)[X1, Y1], Ls); .print(Ls);
    !g(1).
+!g(X) : false.
-!g(X)[A|B] <- .print("first ", A).
