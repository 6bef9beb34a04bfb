# Shared by the calibration diagnosis scripts: a small dense linear solve (Gauss–Jordan with partial
# pivoting), for the Newton steps of their logistic fits (no numpy on the machine).
def solve(H, g):
    n = len(g)
    M = [list(H[i]) + [g[i]] for i in range(n)]
    for c in range(n):
        p = max(range(c, n), key=lambda r: abs(M[r][c]))
        M[c], M[p] = M[p], M[c]
        for r in range(n):
            if r != c:
                f = M[r][c] / M[c][c]
                for k in range(c, n + 1):
                    M[r][k] -= f * M[c][k]
    return [M[i][n] / M[i][i] for i in range(n)]
