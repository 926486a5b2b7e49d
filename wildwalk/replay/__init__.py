"""Replay: the durable episode store on disk, the in-memory n-step sampler, and the rate limiter between them
and the learner."""

from wildwalk.replay.buffer import ReplayBuffer
from wildwalk.replay.rate_limiter import RateLimiter
from wildwalk.replay.store import CorruptEpisodeWarning, EpisodeStore, decode_episode, encode_episode

__all__ = ["CorruptEpisodeWarning", "EpisodeStore", "RateLimiter", "ReplayBuffer", "decode_episode", "encode_episode"]
