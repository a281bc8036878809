// .range with and without a step, counting down, and as a test. Expected output: Jason 3.3.2's
!start.
+!start <-
    if (.range(3,1,5)) { .print(in) };
    if (.range(6,1,5)) { .print(wrong) } else { .print(out) };
    if (.range(4,1,9,3)) { .print(step_not_checked) };
    for (.range(X,1,5)) { .print(a, X) };
    for (.range(X,-3,1)) { .print(b, X) };
    for (.range(X,0,10,3)) { .print(c, X) };
    for (.range(X,5,1,-2)) { .print(d, X) };
    for (.range(X,1,0)) { .print(never) };
    .findall(X, .range(X,2,8,2), L); .print(L);
    .range(Y,7,9); .print(first, Y).
