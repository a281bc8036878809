// .substring: occurrence test, positions (all solutions), the part from a position; terms count
// as their text. Expected output: Jason 3.3.2's
!start.
+!start <-
    if (.substring("b","aaa")) { .print(t1) } else { .print(f1) };
    if (.substring("b","aaa",X)) { .print(t2) } else { .print(f2) };
    if (.substring("a","bbacc")) { .print(t3) } else { .print(f3) };
    for (.substring("a","abbacca",X4)) { .print(pos, X4) };
    for (.substring("ca","abbaccaca",X5,E5)) { .print(pos, X5, " ", E5) };
    if (.substring("a","bbacc",0)) { .print(t6) } else { .print(f6) };
    .substring(a(10),b(t1,a(10)),X7); .print(X7);
    .substring(a(10),b("t1,a(10),kk"),X8); .print(X8);
    .substring(X9,a(10,20),5); .print(X9);
    .substring(X10,a(10,20),5,7); .print(X10);
    .substring("hello world", Y11, 6); .print(Y11);
    if (.substring("test","test_ss",0)) { .print(starts) };
    S = "test_ee"; .length(S, LS); P = LS - 2;
    if (.substring("ee",S,P)) { .print(ends) };
    .print(done).
