"""Serving greedy actions: the policies (cached, fetched from the SDL, hot-swapped), the
batcher (one forward pass per policy for all pending requests) and the front both the Zenoh
queryable and the REST API use (:class:`~services.near_rt_ric.inference.actions.Actions`)."""
