#!/usr/bin/env bash
# A single-node Slurm (Debian 12's slurm-wlm 22.05) on 127.0.0.1 for the Slurm tests: root, no
# systemd. State under $SLURM_TEST_DIR (default /tmp/slurm-local); SLURM_CONF=$SLURM_TEST_DIR/slurm.conf,
# which is where the tests look for it when SLURM_CONF is not set. Final task states come from
# jobcomp/filetxt (no accounting daemon, so no sacct). The daemons are stopped by their PIDs.
# Usage: .ci/slurm.sh install|start|test|stop
set -euo pipefail
D=${SLURM_TEST_DIR:-/tmp/slurm-local}
export SLURM_CONF=$D/slurm.conf
HOST=$(hostname -s)
case "${1:-}" in
install)
  if command -v slurmctld >/dev/null && command -v slurmd >/dev/null && command -v munged >/dev/null; then
    exit 0
  fi
  apt-get update -qq
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends \
      slurmctld slurmd slurm-client munge >/dev/null ;;
start)
  if [ -s $D/slurmctld.pid ] && kill -0 "$(cat $D/slurmctld.pid)" 2>/dev/null; then
    echo "slurm: already running ($SLURM_CONF)"; exit 0
  fi
  mkdir -p $D/ctld $D/d $D/log /run/munge
  chown munge:munge /run/munge; chmod 0755 /run/munge
  if [ ! -s /etc/munge/munge.key ]; then
    dd if=/dev/urandom of=/etc/munge/munge.key bs=1 count=1024 status=none
    chown munge:munge /etc/munge/munge.key; chmod 0400 /etc/munge/munge.key
  fi
  runuser -u munge -- munged          # daemonizes; pid in /run/munge/munged.pid
  for i in $(seq 50); do munge -n >/dev/null 2>&1 && break; sleep 0.1; done
  HW=$(slurmd -C | head -1 | sed 's/^NodeName=[^ ]* //')   # CPUs=.. Boards=.. RealMemory=..
  cat > $SLURM_CONF <<CONF
ClusterName=localtest
SlurmctldHost=$HOST(127.0.0.1)
AuthType=auth/munge
CredType=cred/munge
SlurmUser=root
SlurmdUser=root
StateSaveLocation=$D/ctld
SlurmdSpoolDir=$D/d
SlurmctldPidFile=$D/slurmctld.pid
SlurmdPidFile=$D/slurmd.pid
SlurmctldLogFile=$D/log/slurmctld.log
SlurmdLogFile=$D/log/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
MpiDefault=none
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
ReturnToService=2
MinJobAge=300
KillWait=5
NodeName=$HOST NodeAddr=127.0.0.1 $HW State=UNKNOWN
PartitionName=debug Nodes=$HOST Default=YES MaxTime=INFINITE State=UP
JobCompType=jobcomp/filetxt
JobCompLoc=$D/log/jobcomp.txt
CONF
  slurmctld -f $SLURM_CONF            # add -i to ignore saved state
  slurmd -f $SLURM_CONF
  for i in $(seq 100); do sinfo -h -o %T 2>/dev/null | grep -qx idle && break; sleep 0.1; done
  sinfo ;;
test)
  W=$D/work; rm -rf $W; mkdir -p $W
  cat > $W/array.sh <<'JOB'
#!/bin/bash
#SBATCH --array=0-2
#SBATCH --output=%x_%A_%a.log
echo "task=$SLURM_ARRAY_TASK_ID of job $SLURM_ARRAY_JOB_ID" > result_$SLURM_ARRAY_TASK_ID.txt
JOB
  cd $W && sbatch --wait --chdir=$W array.sh
  ls $W/result_*.txt | wc -l | grep -qx 3 && cat $W/result_*.txt && echo "ARRAY OK" ;;
stop)
  for f in $D/slurmd.pid $D/slurmctld.pid /run/munge/munged.pid; do
    [ -s $f ] || continue; P=$(cat $f); kill -TERM "$P" 2>/dev/null || true
    for i in $(seq 50); do kill -0 "$P" 2>/dev/null || break; sleep 0.2; done
  done ;;
*) echo "usage: $0 install|start|test|stop" >&2; exit 2 ;;
esac
