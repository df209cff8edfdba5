"""The full-dynamics information model of the designer (``schedule --model full``).

* :mod:`~inference.information.dense`: sensitivities and the GP modelling-error covariance
  of the Eq. 9 model (seed 000) on design nodes, Hermite-interpolated to any time;
* :mod:`~inference.information.model`: posterior covariance (seed 001 Eq. 6 with a dense
  measurement covariance) and criterion gradients in the times, segment times and thrust
  direction;
* :mod:`~inference.information.design`: the model as the designer uses it (kernel note,
  criterion indices, the superset bound);
* :mod:`~inference.information.chained_information`: the information of a plan on the chained
  covariance of long arcs, which :mod:`~inference.information.chained_prediction` (before launch)
  and :mod:`~inference.information.remaining_plan` (in flight, many plans at once) share.
"""
