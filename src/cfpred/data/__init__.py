"""Offline datasets: collection with PBVS and random controllers, and loading as validated arrays."""

from cfpred.data.collection import CollectionConfig, collect
from cfpred.data.dataset import DatasetError, OfflineDataset, load_dataset

__all__ = ["CollectionConfig", "DatasetError", "OfflineDataset", "collect", "load_dataset"]
