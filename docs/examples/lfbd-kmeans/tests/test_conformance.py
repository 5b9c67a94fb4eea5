"""The example encoder passes every conformance check of lfbd.testing, one pytest
case per check."""

from lfbd.testing import encoder_checks, parametrize_with_checks
from lfbd_kmeans import KMeansTopMEncoder


@parametrize_with_checks(
    [encoder_checks(KMeansTopMEncoder(n_clusters=8, m=3), name="kmeans-topm")]
)
def test_kmeans_topm_conforms(check):
    check()
