"""Measurement-schedule design (seed 001): the linear model (:mod:`~oed.design.linear_model`),
the posterior covariance and criteria (:mod:`~oed.design.information`), the design problem
(:mod:`~oed.design.problem`), the IPOPT optimisers (:mod:`~oed.design.local`), the convex
relaxation with its certified bound (:mod:`~oed.design.relaxation`), the figures
(:mod:`~oed.design.plots`) and the schedule workflow (:func:`oed.design.schedule.schedule`,
exported as ``oed.schedule``)."""
