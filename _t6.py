import numpy as np, torch
from roacert._region import Domain, Region
from roacert.ground_truth import discrete_linear_quadratic_case
case = discrete_linear_quadratic_case(2, random_state=2)
LO, HI = np.array([-1.0, -0.5]), np.array([1.0, 0.8])
Pinv=np.linalg.inv(case.V.P); d=np.diag(Pinv)
exact=float(np.min(np.minimum(HI,-LO)**2/d)); print(exact, d)
dom=Domain.of((LO,HI),2)
r=Region(case.system, case.V, 1.001*exact, domain=dom)
print(r.quadratic_form())
print(r.contain_counterexample())
