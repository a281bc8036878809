// .setof: distinct solutions in Jason's order of terms (numbers, strings, lists, literals);
// .sort uses the same order. Expected output: Jason 3.3.2's
!start.
+!start <-
    +a(30); +a(20); +c(100); +c(200); +c(100); +b(1,2); +b(3,4); +b(5,6);
    .setof(X, a(X), L1); .print(L1);
    .setof(X, c(X), L2); .print(L2);
    .setof(c(Y,X), b(X,Y), L3); .print(L3);
    .setof(r(X,V1,V2), (a(X) & b(V1,V2) & V1*V2 < X), L4); .print(L4);
    .setof(X, .member(X, [b, "s", 3, f(1), 1.5, a, [1], f(0,0), ~a, 2, b, 3.0, "s"]), L5); .print(L5);
    .setof(X, nothing(X), L6); .print(L6);
    .findall(X, c(X), L7); .print(L7);
    .sort([b, "s", 3, f(1), 1.5, a, [1], f(0,0), ~a, 2, g(b), g(a,b), [0,1], [2], "a", ~b(1), b(1), p[x], p, 1], L8);
    .print(L8);
    if (f(1) < f(0,0)) { .print(lt) } else { .print(ge) };
    if ("b" < a) { .print(string_first) };
    if ([9] < a) { .print(list_first) }.
