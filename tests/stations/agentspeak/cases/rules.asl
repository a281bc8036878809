parent(tom, bob).
parent(bob, ann).
parent(bob, pat).
parent(pat, jim).
anc(X, Y) :- parent(X, Y).
anc(X, Y) :- parent(X, Z) & anc(Z, Y).
grand(X, Y) :- parent(X, Z) & parent(Z, Y).
sibling(X, Y) :- parent(P, X) & parent(P, Y) & X \== Y.
big(N) :- N > 10 | N < -10.
!start.
+!start <-
    .findall(Y, anc(tom, Y), L); .print("descendants of tom: ", L);
    .findall(X-Y, grand(X, Y), G); .print("grand: ", G);
    .count(anc(_, _), N); .print("anc pairs: ", N);
    ?sibling(ann, S); .print("sibling of ann: ", S);
    if (big(20) & big(-20) & not big(5)) { .print("big ok") };
    if (anc(jim, _)) { .print("wrong") } else { .print("jim has no descendants") }.
